use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong while tracking; each variant names the file, frame or value.
#[derive(Debug, Error)]
pub enum TrackError {
    #[error("{}: {message}", path.display())]
    Input { path: PathBuf, message: String },
    #[error("frame {frame}: {message}")]
    Frame { frame: usize, message: String },
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
    #[error(transparent)]
    Cv(#[from] stereo_cv::CvError),
    #[error(transparent)]
    Depth(#[from] stereo_depth::DepthError),
    #[error("{}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

impl TrackError {
    pub fn input(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        TrackError::Input {
            path: path.into(),
            message: message.into(),
        }
    }

    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        TrackError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    pub fn frame(frame: usize, message: impl Into<String>) -> Self {
        TrackError::Frame {
            frame,
            message: message.into(),
        }
    }
}

/// Shorthand for OpenCV results inside this crate.
pub(crate) fn cv<T>(r: opencv::Result<T>, what: impl FnOnce() -> String) -> Result<T, TrackError> {
    use stereo_cv::CvContext;
    r.cv_context(what).map_err(TrackError::from)
}
