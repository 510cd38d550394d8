use std::path::PathBuf;

use thiserror::Error;

/// Errors at the OpenCV edge, each naming the file or the operation that failed. The
/// underlying I/O or OpenCV error is the `source()`: print the chain (`{:#}` with anyhow).
#[derive(Debug, Error)]
pub enum CvError {
    #[error("{}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error("OpenCV failed in {context}")]
    OpenCv { context: String, source: opencv::Error },
    #[error("{0}")]
    Invalid(String),
}

impl CvError {
    pub fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        CvError::File {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Attach a context to an OpenCV result.
pub trait CvContext<T> {
    fn cv_context(self, context: impl FnOnce() -> String) -> Result<T, CvError>;
}

impl<T> CvContext<T> for Result<T, opencv::Error> {
    fn cv_context(self, context: impl FnOnce() -> String) -> Result<T, CvError> {
        self.map_err(|source| CvError::OpenCv {
            context: context(),
            source,
        })
    }
}
