use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong in `stereo-slam`, each naming the file, frame or parameter.
#[derive(Debug, Error)]
pub enum SlamError {
    /// The input frames do not make a usable sequence (counts, gaps, sizes).
    #[error("{what}: {message}")]
    Input { what: String, message: String },
    /// A parameter is outside its allowed range.
    #[error("parameter `{key}` = {value}: {rule}")]
    Param {
        key: String,
        value: String,
        rule: String,
    },
    /// A trajectory / ground-truth file is unusable.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// The depth matcher failed.
    #[error(transparent)]
    Depth(#[from] stereo_depth::DepthError),
    /// An OpenCV call or an image file failed.
    #[error(transparent)]
    Cv(#[from] stereo_cv::CvError),
}

impl SlamError {
    pub(crate) fn input(what: impl Into<String>, message: impl Into<String>) -> Self {
        SlamError::Input {
            what: what.into(),
            message: message.into(),
        }
    }

    pub(crate) fn param(key: &str, value: impl ToString, rule: impl Into<String>) -> Self {
        SlamError::Param {
            key: key.to_owned(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    pub(crate) fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        SlamError::File {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Attach a context to an OpenCV result, as a [`SlamError`].
pub(crate) trait CvResultExt<T> {
    fn ctx(self, what: &str) -> Result<T, SlamError>;
}

impl<T> CvResultExt<T> for Result<T, opencv::Error> {
    fn ctx(self, what: &str) -> Result<T, SlamError> {
        use stereo_cv::CvContext;
        self.cv_context(|| what.to_owned()).map_err(SlamError::from)
    }
}
